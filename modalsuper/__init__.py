"""modalsuper: closed-form modal-superposition elastodynamics of free elastic bodies.

``import modalsuper as ms`` is enough for a whole session; the names below are
re-exported from the stage packages, in pipeline order::

    geometry -> fem -> modal -> loads / contact -> response -> sensors -> spectra / conservation
             -> report
                                                                workflows: scene, run, demo

>>> import modalsuper as ms
>>> body = ms.box_mesh(1.0, 0.2, 0.2, n=(2, 1, 1), order=2)
>>> model = ms.FEModel.from_body(body, ms.Material(E=1e6, nu=0.3, rho=1000.0))
>>> basis = ms.ModalBasis.compute(model, n_modes=4)
>>> basis.n_rigid, basis.n_modes
(6, 4)

`docs/architecture.md` is the map: which object crosses which boundary, and
where a new load, solver or output goes.
"""

__version__ = "0.1.0"

from .conventions import COMPONENTS, MOTIONS, QUANTITIES
from .geometry import (Body, MeshError, bar, box_mesh, camel, horse, load_mesh,
                       merge_coincident_nodes, save, sphere)
from .geometry.shapes import DEFAULT_INSERT_BOX
from .fem import FEModel, Material, RigidInsert
from .modal import ModalBasis, effective_mass, get_basis
from .loads import (HalfSine, Haversine, Hertz, Load, NodeSetForce, PatchTraction,
                    ForceHistories, PiecewiseLinear, PointForce, Rectangle, Tabulated, Triangle,
                    WallImpact)
from .contact import ContactResult, RigidWall, solve_contact
from .floating import (CoupledResponse, FloatingResponse, TorqueFreeRotation, TumblingMotion,
                       coupled_response, floating_response, tumbling_motion)
from .response import DirectResult, ModalResponse, Observation, integrate, modal_response, observe
from .sensors import Sensor, SensorSet, Signals, paper_sensors
from .spectra import amplitude_spectrum, identify, line_spectrum, rotating_line_spectrum
from .conservation import balance
from .workflows import Scene, run_scene

__all__ = [
    "__version__", "MOTIONS", "COMPONENTS", "QUANTITIES",
    # geometry
    "Body", "MeshError", "load_mesh", "save", "box_mesh", "horse", "camel", "sphere", "bar",
    "DEFAULT_INSERT_BOX", "merge_coincident_nodes",
    # fem
    "Material", "FEModel", "RigidInsert",
    # modal
    "ModalBasis", "get_basis", "effective_mass",
    # loads
    "Load", "PointForce", "NodeSetForce", "PatchTraction", "Rectangle", "HalfSine", "Hertz",
    "Haversine", "Triangle", "Tabulated", "PiecewiseLinear", "WallImpact", "ForceHistories",
    # contact
    "RigidWall", "solve_contact", "ContactResult",
    # floating frame
    "TorqueFreeRotation", "floating_response", "FloatingResponse", "coupled_response",
    "CoupledResponse", "tumbling_motion", "TumblingMotion",
    # response
    "modal_response", "observe", "ModalResponse", "Observation", "integrate", "DirectResult",
    # sensors, spectra, conservation
    "Sensor", "SensorSet", "Signals", "paper_sensors", "amplitude_spectrum", "line_spectrum",
    "identify", "rotating_line_spectrum", "balance",
    # workflows
    "Scene", "run_scene",
]
