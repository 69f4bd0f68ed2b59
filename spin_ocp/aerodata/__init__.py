"""Aerodynamic data base: table files -> validated arrays -> report processing -> interpolants."""
