"""The µC program (MicroPython-compatible), its byte protocol and a simulated machine."""
