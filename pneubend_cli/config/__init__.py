"""Validated configuration: strict pydantic models for controller, plant, references and experiment."""
