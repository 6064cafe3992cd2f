"""AGRO common contracts: parameters, topics and QoS, node start-up and shutdown, the gate."""
