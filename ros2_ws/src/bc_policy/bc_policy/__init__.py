"""Virtual demonstrations, behaviour cloning and the policy server node."""
