"""AGRO control: mode manager (ground / freefall / landing) and the aerial attitude controller."""
