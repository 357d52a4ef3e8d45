"""bigrasp.grasp"""
