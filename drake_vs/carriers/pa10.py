"""The PA10-like 6-DOF arm with an eye-in-hand camera, shipped with the package.

Frames follow Drake's monogram notation: W is the world frame and B the arm's base
frame. The arm's joints, base to flange, are JOINTS (angles [rad]); CAMERA_FRAME is
0.05 m beyond the flange, with +z along the optical axis pointing out of the flange.
"""

from pathlib import Path

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

MODELS = Path(__file__).parent / "models"
JOINTS = ("S1", "S2", "E1", "E2", "W1", "W2")
CAMERA_FRAME = "camera"


def add_pa10(plant: MultibodyPlant, X_WB: RigidTransform) -> ModelInstanceIndex:
    """Adds the arm to an unfinalized plant, its base welded at X_WB (pose of base B in world W, [m]).

    Returns the arm's model instance, named "pa10".
    """
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    (model,) = parser.AddModelsFromUrl("package://drake_vs_models/pa10/pa10.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model), X_WB)
    return model
