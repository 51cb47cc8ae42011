"""Declaring models and exporting them as FMUs: declaration, value references and dependencies,
C code generation, modelDescription.xml, compile and package, the generic C runtime, the model
registry, and the monolithic sympy reference of connected declarations."""
