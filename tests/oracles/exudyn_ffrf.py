"""An independent floating-frame model: Exudyn's ObjectFFRFreducedOrder built from modalsuper's M, K and modes.

`exudyn_floating(basis, model, fr, t)` builds, from the same consistent mass
and stiffness matrices (scipy CSR), the nodes (relative to the centre of mass)
and the elastic modes of `basis`, Exudyn's reduced-order floating frame of
reference body (``FEMinterface`` -> ``ObjectFFRFreducedOrderInterface``), starts
it from the initial state of the decoupled `FloatingResponse` `fr` (centre of
mass, R(t_start), angular velocity, modal q and q'), integrates it with
Exudyn's explicit DOPRI5 at the given tolerances and returns, at the times `t`,
the orientation R (n_t, 3, 3), the inertial angular velocity (n_t, 3), the
modal coordinates (n_t, N) and the inertial velocity of given reference points
(nodes). Exudyn's own code (C++ mass matrix and quadratic velocity vector of
the FFRF, its Euler-parameter node and integrator) is the oracle here;
modalsuper supplies only the matrices and the initial state.
"""

from __future__ import annotations

import numpy as np


def exudyn_floating(basis, model, fr, t, *, nodes=(), rtol=1e-10, atol=1e-10, max_step=None,
                    node_type="NodeType.RotationRotationVector", solver="DOPRI5"):
    """Exudyn FFRF reduced-order motion from the state of `fr` at `t` (absolute times >= t_start).

    `max_step` bounds Exudyn's step (default 1 / omega_max, s), which is also
    the first trial step after each output time. Returns a dict with ``t``, ``R`` (n_t, 3, 3), ``omega`` (n_t, 3, inertial),
    ``q`` (n_t, N), ``velocity`` (n_nodes, 3, n_t) of the given `nodes`, ``cpu`` (s)
    and ``steps``.
    """
    import time

    import exudyn as exu
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

    t = np.asarray(t, dtype=np.float64)
    Xc = np.asarray(model.center_of_mass, dtype=np.float64)
    fem = FEMinterface()
    fem.nodes = {"Position": np.asarray(model.body.points, dtype=np.float64) - Xc}
    fem.massMatrix = model.M.tocsr()
    fem.stiffnessMatrix = model.K.tocsr()
    phi = np.asarray(basis.phi, dtype=np.float64)
    fem.modeBasis = {"matrix": phi, "type": "NormalModes"}
    fem.eigenValues = np.asarray(basis.omega, dtype=np.float64) ** 2
    cms = ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType=node_type)

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    R0, Om0 = fr.rotation.at(0.0)
    obj = cms.AddObjectFFRFreducedOrder(mbs, positionRef=fr.com_start, initialVelocity=fr.com_velocity,
                                        rotationMatrixRef=R0, initialAngularVelocity=Om0)
    nG = obj["nGenericODE2"]
    mbs.SetNodeParameter(nG, "initialCoordinates", list(np.asarray(fr.q_start)))
    mbs.SetNodeParameter(nG, "initialCoordinates_t", list(np.asarray(fr.qd_start)))
    oF = obj["oFFRFreducedOrder"]
    nR = obj["nRigidBody"]
    nodes = [int(k) for k in nodes]
    mbs.Assemble()

    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    t0, t1 = fr.t_start, float(t.max())
    ti.startTime, ti.endTime = 0.0, t1 - t0
    n_out = t.size
    if max_step is None:  # an upper bound of the step (also the first trial step of each interval)
        max_step = 1.0 / float(np.max(basis.omega))
    ti.automaticStepSize = True
    ti.relativeTolerance, ti.absoluteTolerance = rtol, atol
    ti.verboseMode = 0
    ss.solution.file.write = False
    ss.show.statistics = False
    if "RotVec" in node_type or "RotationVector" in node_type:
        ti.explicit.useLieGroupIntegration = True
    ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
    ti.solverType = getattr(exu.DynamicSolverType, solver)

    # step to each output time and read the state there
    R = np.empty((n_out, 3, 3))
    omega = np.empty((n_out, 3))
    q = np.empty((n_out, phi.shape[1]))
    vel = np.empty((len(nodes), 3, n_out))
    order = np.argsort(t)
    cpu = time.process_time()
    steps = 0
    tau_prev = 0.0
    for k in order:
        tau = float(t[k] - t0)
        if tau > tau_prev:
            ti.startTime, ti.endTime = tau_prev, tau
            ti.numberOfSteps = max(1, int(np.ceil((tau - tau_prev) / max_step)))
            mbs.SolveDynamic(ss, updateInitialValues=True)
            tau_prev = tau
        R[k] = np.asarray(mbs.GetNodeOutput(nR, exu.OutputVariableType.RotationMatrix)).reshape(3, 3)
        omega[k] = mbs.GetNodeOutput(nR, exu.OutputVariableType.AngularVelocity)
        q[k] = mbs.GetNodeOutput(nG, exu.OutputVariableType.Coordinates)
        for m, node in enumerate(nodes):
            vel[m, :, k] = mbs.GetObjectOutputSuperElement(oF, exu.OutputVariableType.Velocity, node)
    cpu = time.process_time() - cpu
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(q))):
        raise RuntimeError("Exudyn's FFRF integration returned non-finite states")
    return dict(t=t, R=R, omega=omega, q=q, velocity=vel, cpu=cpu, steps=steps)
