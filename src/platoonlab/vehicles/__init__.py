"""Vehicle dynamics, leader profiles and external disturbances."""
