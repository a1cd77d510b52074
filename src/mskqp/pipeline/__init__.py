"""The pipeline: case → kinematics → muscles → problem → solver chain → certified Result."""
