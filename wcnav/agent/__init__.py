"""What the chair believes: pure numpy (and the compiled ray caster). Never imports a simulator."""
