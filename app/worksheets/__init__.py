"""Worksheets: the paper's lab forms (instruction, observation, conclusion), answers, grading."""
