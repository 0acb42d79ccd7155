"""stiffmill.aml -- AutomationML/PPR import and export (CAEX 2.15 / 3.0 -> a core MillingTask)."""
