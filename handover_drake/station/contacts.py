"""The plant's contact results as one list of body pairs, point and hydroelastic alike."""

import dataclasses

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import BodyIndex


@dataclasses.dataclass(frozen=True)
class BodyContact:
    """One contact: the force on body_b by body_a (W) applied at point_W."""

    body_a: BodyIndex
    body_b: BodyIndex
    force_W: np.ndarray
    point_W: np.ndarray


class ContactPairs:
    """Reads a plant's ContactResults as BodyContacts.

    A point pair's contact_force() acts on its body B; a hydroelastic contact's F_Ac_W acts
    on the body of the surface's id_M (its B here), at the surface's centroid.
    """

    def __init__(self, plant: MultibodyPlant):
        self._body_of = {
            geometry: body.index()
            for body in (plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()))
            for geometry in plant.GetCollisionGeometriesForBody(body)
        }

    def __call__(self, results: ContactResults) -> list[BodyContact]:
        contacts = []
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            contacts.append(BodyContact(info.bodyA_index(), info.bodyB_index(),
                                        np.asarray(info.contact_force()),
                                        np.asarray(info.contact_point())))
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            contacts.append(BodyContact(self._body_of[surface.id_N()],
                                        self._body_of[surface.id_M()],
                                        np.asarray(info.F_Ac_W().translational()),
                                        np.asarray(surface.centroid())))
        return contacts
