"""Optimal control: analytic minimum-time laws, switching surfaces, direct multiple shooting."""
