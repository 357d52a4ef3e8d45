"""bigrasp.sim"""
