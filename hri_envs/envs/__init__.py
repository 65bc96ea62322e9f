"""The registered environments (one module per env concept) and their shared base."""
