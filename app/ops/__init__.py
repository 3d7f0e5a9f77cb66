"""What operators and load balancers ask of a server process."""
