"""A robot from the scenario's description: Drake's model directives, processed into a plant.

The plant's world frame is W, the desired camera frame. The shipped models are the
package ``drake_vs_models`` (``drake_vs/carriers/models``): a PA10-like 6-DOF arm, a
7-DOF arm and a UR5e-like 6-DOF arm (``ur_like``), each with a ``camera`` frame 0.05 m
beyond its flange (+z the optical axis).
Every problem with a description is a ScenarioError naming it in one line.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from drake_vs.carriers.model_files import check_model_files
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.schema import RobotConfig

MODELS = Path(__file__).parent / "models"


@dataclass(frozen=True)
class Robot:
    """The robot in a plant: the model instance the servo moves and its camera frame C."""

    model: ModelInstanceIndex
    camera: Frame


def add_robot(plant: MultibodyPlant, robot: RobotConfig) -> Robot:
    """Processes the robot's directives into an unfinalized plant and sets its gravity;
    returns the controlled model and the camera frame (check_robot checks them once the
    plant is finalized)."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    try:
        for package_xml in robot.packages:
            parser.package_map().AddPackageXml(package_xml)
    except RuntimeError as e:
        raise ScenarioError(f"robot.packages: {drake_message(e)}") from None
    check_model_files(parser.package_map(), robot.directives)
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.ERROR)  # a model's warnings would break the one line of an error
    try:
        added = ProcessModelDirectives(ModelDirectives(directives=robot.directives), plant, parser)
    except (RuntimeError, MemoryError) as e:
        raise ScenarioError(f"robot.directives: {drake_message(e)}") from None
    finally:
        drake_log.setLevel(level)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(robot.gravity, dtype=float))
    model = _model_instance(plant, robot, [info.model_name for info in added])
    return Robot(model, _camera_frame(plant, robot, model))


def check_robot(plant: MultibodyPlant, robot: Robot) -> None:
    """Raises ScenarioError unless, in the finalized plant, the robot's model has joints, all
    of them actuated, and no other model can move."""
    name = plant.GetModelInstanceName(robot.model)
    dofs = plant.num_velocities(robot.model)
    if dofs == 0:
        raise ScenarioError(f"robot.model_instance {name!r} has no joints to move")
    actuated = plant.num_actuated_dofs(robot.model)
    if actuated != dofs:
        raise ScenarioError(
            f"robot.model_instance {name!r}: {actuated} of its {dofs} joints are actuated; "
            "the servo needs an actuator on every joint (a URDF transmission, an SDFormat drake:actuator)"
        )
    actuated_joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices(robot.model)]
    starts = [joint.position_start() for joint in actuated_joints]
    if starts != sorted(starts):
        raise ScenarioError(
            f"robot.model_instance {name!r}: its actuators are declared in another order than its joints "
            "(list the transmissions in the order of the joints)"
        )
    for i in range(plant.num_model_instances()):
        other = ModelInstanceIndex(i)
        if other != robot.model and plant.num_velocities(other) > 0:
            raise ScenarioError(
                f"robot: model {plant.GetModelInstanceName(other)!r} can move; only robot.model_instance "
                f"{name!r} may (weld the others with add_weld)"
            )


def base_body(plant: MultibodyPlant, model: ModelInstanceIndex):
    """The model's body welded to the world (its base), or else its first body."""
    welded = {int(body.index()) for body in plant.GetBodiesWeldedTo(plant.world_body())}
    bodies = plant.GetBodyIndices(model)
    return plant.get_body(next((b for b in bodies if int(b) in welded), bodies[0]))


def joint_names(plant: MultibodyPlant, model: ModelInstanceIndex) -> list[str]:
    """The names of the model's joints that have positions, in the order of its q."""
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(model)]
    joints = sorted((j for j in joints if j.num_positions() > 0), key=lambda j: j.position_start())
    return [j.name() for j in joints]


def _model_instance(plant: MultibodyPlant, robot: RobotConfig, added: list[str]) -> ModelInstanceIndex:
    if robot.model_instance is None:
        if len(added) != 1 or not added[0]:
            raise ScenarioError(
                f"robot.model_instance must name the model the servo moves: the directives add {len(added)} "
                f"({', '.join(added)})"
            )
        return plant.GetModelInstanceByName(added[0])
    if not robot.model_instance or not plant.HasModelInstanceNamed(robot.model_instance):
        raise ScenarioError(
            f"robot.model_instance {robot.model_instance!r} is not a model of the directives "
            f"(they add: {', '.join(added)})"
        )
    return plant.GetModelInstanceByName(robot.model_instance)


def _camera_frame(plant: MultibodyPlant, robot: RobotConfig, model: ModelInstanceIndex) -> Frame:
    scope, _, local = robot.camera_frame.rpartition("::")
    instance = model
    if scope:
        if not plant.HasModelInstanceNamed(scope):
            raise ScenarioError(f"robot.camera_frame {robot.camera_frame!r}: there is no model {scope!r}")
        instance = plant.GetModelInstanceByName(scope)
    name = robot.camera_frame
    if not plant.HasFrameNamed(local, instance):
        model_name = plant.GetModelInstanceName(instance)
        raise ScenarioError(f"robot.camera_frame {name!r} is not a frame of model {model_name!r}")
    frame = plant.GetFrameByName(local, instance)
    carrier = frame.body().model_instance()
    if carrier != model:
        raise ScenarioError(
            f"robot.camera_frame {name!r} is on {plant.GetModelInstanceName(carrier)!r}, "
            f"not on the model the servo moves ({plant.GetModelInstanceName(model)!r})"
        )
    return frame


def drake_message(error: Exception, limit: int = 400) -> str:
    """Drake's message on one line, without its own 'error: ' prefix, at most `limit`
    characters."""
    text = " ".join(line.strip() for line in str(error).strip().splitlines()) or type(error).__name__
    text = text.removeprefix("error: ")
    return text if len(text) <= limit else text[: limit - 3] + "..."
