"""Switching visual servoing that keeps every feature in the field of view, on Drake."""
