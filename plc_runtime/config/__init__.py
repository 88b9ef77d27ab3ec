"""The configuration: YAML in, frozen and validated dataclasses out; the cell and the scenario schemas."""
