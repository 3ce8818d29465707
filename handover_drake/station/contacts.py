"""The plant's contact results as one list of body pairs, point and hydroelastic alike."""

import dataclasses
from collections.abc import Sequence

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
            geometry: int(body.index())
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
            contacts.append(BodyContact(BodyIndex(self._body_of[surface.id_N()]),
                                        BodyIndex(self._body_of[surface.id_M()]),
                                        np.asarray(info.F_Ac_W().translational()),
                                        np.asarray(surface.centroid())))
        return contacts

    def on_bodies(
        self, results: ContactResults, bodies: Sequence[BodyIndex]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Summed contact force on each of `bodies` (n x 3 [N], frame W) and the force-weighted
        mean of its contact points (n x 3 [m], zeros without contact).

        Reads the results in place and skips every contact that touches none of `bodies`,
        so its cost grows with the contacts on them, not with the scene's.
        """
        row = {int(b): k for k, b in enumerate(bodies)}
        forces, moments, weights = np.zeros((len(row), 3)), np.zeros((len(row), 3)), np.zeros(
            len(row))

        def add(body_a: int, body_b: int, force_W, point_W) -> None:
            for body, sign in ((body_b, 1.0), (body_a, -1.0)):
                k = row.get(body)
                if k is not None:
                    f = sign * np.asarray(force_W)
                    w = float(np.linalg.norm(f))
                    forces[k] += f
                    moments[k] += w * np.asarray(point_W)
                    weights[k] += w

        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if a in row or b in row:
                add(a, b, info.contact_force(), info.contact_point())
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            a, b = self._body_of[surface.id_N()], self._body_of[surface.id_M()]
            if a in row or b in row:
                add(a, b, info.F_Ac_W().translational(), surface.centroid())
        points = np.divide(moments, weights[:, None], out=np.zeros_like(moments),
                           where=weights[:, None] > 0.0)
        return forces, points
