"""The control laws of the package, each written once in the law subset (``ballbot.law``).

Every module here holds only law functions and numeric constants, so that the printers of
:mod:`ballbot.targets` can print all of it: the Python target runs these functions as they are,
the compiled loop and the C export are printed from their source.
"""
