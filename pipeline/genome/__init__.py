"""Genome formats (skeleton, bodyplan), their checks, and body-plan expansion."""
