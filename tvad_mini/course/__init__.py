"""The course machinery: exercises generated from solutions (`exercises`), plain-words grading
(`grading`), one grader module per problem set (`ps01_aliasing` ... `ps08_aliasing_cost`), each named
like its notebook in solutions/, and an nbgrader course folder for instructors (`nbgrader_course`)."""
from .exercises import RAISES, ROOT, generate_exercises, make_exercise, set_number, stale_exercises
from .grading import CheckFailed, check_against_reference, describe_difference

__all__ = ["CheckFailed", "RAISES", "ROOT", "check_against_reference", "describe_difference", "generate_exercises",
           "make_exercise", "set_number", "stale_exercises"]
