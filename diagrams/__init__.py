"""The shipped scenario and sweep files, installed as the package drake_vs.diagrams."""
