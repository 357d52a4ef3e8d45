"""bigrasp.nets"""
