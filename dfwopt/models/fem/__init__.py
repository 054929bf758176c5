"""The finite-element BHA and drillstring (seed sec 3.5): assembly and reduction, the buckling of
the string under its static axial load, and its linear delay model.
"""
