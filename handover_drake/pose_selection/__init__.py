"""Second-hand pose selection (Sec. 3.4): candidates, 14-DOF chain IK, ranking, avoidance."""
