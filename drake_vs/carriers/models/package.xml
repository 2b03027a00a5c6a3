<?xml version="1.0"?>
<package format="2">
  <name>drake_vs_models</name>
  <version>0.1.0</version>
  <description>Robot models used by drake_vs, each with an eye-in-hand camera frame: a PA10-like 6-DOF arm, a 7-DOF redundant arm and a UR5e-like 6-DOF arm.</description>
  <maintainer email="drake-vs@example.com">drake_vs</maintainer>
  <license>BSD-3-Clause</license>
</package>
