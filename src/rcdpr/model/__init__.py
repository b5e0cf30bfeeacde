"""Problem description of a reconfigurable cable-driven parallel robot (paper §2.1, §3.1-3.5, §4.1).

A problem is a YAML file (format: ``docs/problem-format.md``) with five parts:

* ``robot`` — constant design parameters (Step I, §3.1): cables, platform anchor points
  :math:`b_i^p` (eqs. 25-32), cable stiffness, tension limits (eq. 5, §4.1.1);
* ``layout`` — exit-point parametrization (Step II, §3.2): named design parameters with discrete
  value sets and exit points :math:`a_{i,c}^b` written as expressions (eqs. 33-36, 41-44);
  their product is the configuration set (Step III, §3.3), see :class:`ConfigurationSet`;
* ``task`` — platform mass, process-wrench bounds (eqs. 1-2), platform orientation and the
  pose-error thresholds (eqs. 8-9) (Step IV, §3.4);
* ``environment`` — obstacles as spheres, capsules, cylinders, boxes and triangle meshes (§3.5.3);
* ``path`` — the task path (§3.4), validated by :class:`rcdpr.path.PathSpec`.

Everything is validated with pydantic (unknown fields are rejected everywhere). Every failure is
an :class:`rcdpr.errors.ProblemError` whose ``field`` is a dotted path such as
``robot.anchors[3]`` or ``layout.parameters.v1.values[2]``.

Public contract: the configuration index order is the product of the value sets in declared
parameter order, **last parameter varying fastest** (``numpy.unravel_index(j, shape)``, C order).
"""

from rcdpr.model.environment import Box, Capsule, Cylinder, Environment, Mesh, Sphere
from rcdpr.model.fields import DEFAULT_GRAVITY, VALUE_TOLERANCE, problem_error
from rcdpr.model.layout import BaseBox, ConfigurationSet, Layout, Parameter
from rcdpr.model.loader import bundled_case_path, bundled_cases, load_problem, parse_problem
from rcdpr.model.pose import Orientation, Pose
from rcdpr.model.problem import Problem
from rcdpr.model.robot import Motor, Robot
from rcdpr.model.task import Task

__all__ = [
    "Problem", "Robot", "Motor", "Layout", "Parameter", "BaseBox", "Task", "Orientation", "Pose",
    "Environment", "Sphere", "Capsule", "Cylinder", "Box", "Mesh", "ConfigurationSet",
    "load_problem", "parse_problem", "bundled_cases", "bundled_case_path", "problem_error",
    "DEFAULT_GRAVITY", "VALUE_TOLERANCE",
]
