"""Courses, groups and teams."""
