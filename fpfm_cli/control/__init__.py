"""One robot's brain: perception, the forces of Eqs. (1)-(3), the FIS, the controller of Eq. (4)."""
