"""AGRO simulator: airborne and landing dynamics, a drop-in for the hardware drivers."""
