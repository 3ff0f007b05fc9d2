"""Drive a running simulated cell from Python: belt_client.cell_client.CellClient."""
