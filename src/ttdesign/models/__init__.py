"""The physical models: one Drake system per component (:mod:`ttdesign.models.systems`), the
gimbal kinematics with its static errors, the structure's mass properties, the SDF
MultibodyPlant, the adapter from a design to the components' parameters, and the one builder
of the table Diagram. Imports only :mod:`ttdesign.design`."""
