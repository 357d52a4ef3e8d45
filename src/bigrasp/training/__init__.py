"""bigrasp.training"""
