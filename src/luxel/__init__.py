"""luxel"""
