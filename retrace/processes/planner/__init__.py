"""The planner process (kind ``planner``): ``retrace teach ROUTE`` and ``retrace repeat ROUTE``."""
