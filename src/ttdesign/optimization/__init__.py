"""What the tool prescribes: error budgets allocated by Drake's MathematicalProgram, servo and
estimator tuning, sensor calibration. Imports analysis, models and design, never report."""
