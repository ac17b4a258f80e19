"""Geometry: the view synthesis of Fig. 2a, RobotCar's SE(3) conventions, UTM."""
