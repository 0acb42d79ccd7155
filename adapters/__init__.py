"""stiffmill.adapters -- packaging for other tools: resource files, robot programs, plots, the FMU builder."""
