"""The ground reaction's moment about the right knee, in the tibia's frame, through stance.

Why the MRI knee's medial share at the first peak of the shared walking trial is low
(docs/knee_secondary_kinematics.md): the external knee adduction moment of this subject is
small. For each time the model (subject01.osim) is posed from the reference IK and the right
plate's force is taken about the knee joint's centre; printed in the tibia body's axes
(x anterior: the frontal-plane moment; z lateral: flexion), with the vertical force.
Inertia of the shank and foot is left out (small in stance).

Run: python3 docs/scripts/knee_frontal_moment.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

D = Path(__file__).resolve().parents[3] / "shared" / "data" / "opensim_gait10dof18musc"


def main() -> None:
    import opensim as osim

    model = osim.Model(str(D / "subject01.osim"))
    state = model.initSystem()
    ik = osim.TimeSeriesTable(str(D / "reference" / "subject01_walk_IK.mot"))
    grf = osim.TimeSeriesTable(str(D / "subject01_walk_grf.mot"))
    g_labels, g_time, G = list(grf.getColumnLabels()), np.array(grf.getIndependentColumn()), grf.getMatrix().to_numpy()
    q_labels, q_time, Q = list(ik.getColumnLabels()), np.array(ik.getIndependentColumn()), ik.getMatrix().to_numpy()
    coords, tibia, knee = model.getCoordinateSet(), model.getBodySet().get("tibia_r"), model.getJointSet().get("knee_r")
    bw = model.getTotalMass(state) * 9.81
    print(f"body weight {bw:.0f} N; moments of the right ground reaction about the knee centre (N·m)")
    print(f"{'t (s)':>6} {'Fy (N)':>8} {'frontal (x)':>12} {'axial (y)':>10} {'flexion (z)':>12}")
    for t in np.arange(0.60, 1.45, 0.04):
        k = int(np.argmin(abs(q_time - t)))
        for i, name in enumerate(q_labels):
            c = coords.get(name)
            c.setValue(state, np.radians(Q[k, i]) if c.getMotionType() == 1 else Q[k, i], False)
        model.assemble(state)
        model.realizePosition(state)
        g = int(np.argmin(abs(g_time - t)))
        F = np.array([G[g, g_labels.index(f"ground_force_v{a}")] for a in "xyz"])
        P = np.array([G[g, g_labels.index(f"ground_force_p{a}")] for a in "xyz"])
        centre = knee.getChildFrame().getPositionInGround(state).to_numpy()
        rot = tibia.getTransformInGround(state).R()
        R = np.array([[rot.get(i, j) for j in range(3)] for i in range(3)])
        M = R.T @ np.cross(P - centre, F)
        print(f"{t:6.2f} {F[1]:8.1f} {M[0]:12.1f} {M[1]:10.1f} {M[2]:12.1f}")


if __name__ == "__main__":
    main()
