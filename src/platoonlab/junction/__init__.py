"""Cooperative crossing of an unsignalized junction as a virtual platoon (Petrillo 2018 seed,
"Cooperative driving at traffic junction ... as Virtual Platoon")."""
