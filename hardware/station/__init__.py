"""The station agent: device interface, agent loop and the agent ⇄ server wire protocol."""
