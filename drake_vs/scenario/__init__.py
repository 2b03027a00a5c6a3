"""Scenarios: the file's schema, loading and checks, and the servo spec built from one."""

from drake_vs.scenario.checks import ScenarioError, check_scenario, load_scenario
from drake_vs.scenario.schema import Scenario
from drake_vs.scenario.spec import compile_servo, servo_spec

__all__ = ["Scenario", "ScenarioError", "compile_servo", "check_scenario", "load_scenario", "servo_spec"]
