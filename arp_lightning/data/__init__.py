"""Trajectory stores, DataModules, and the collect / label stages."""
