"""bigrasp.objects"""
