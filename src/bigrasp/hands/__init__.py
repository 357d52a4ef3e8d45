"""bigrasp.hands"""
