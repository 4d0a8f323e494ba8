"""pybullet simulator of the cop_balance biped (Ito et al. 2003, section 4)."""
