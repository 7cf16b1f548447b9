"""tactopt: which touch sensors does a tactile robot hand need, and how many?"""

__version__ = "0.1.0"
