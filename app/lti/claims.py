"""The LTI 1.3 claim names nxtlab reads, and the roles it maps to course roles."""

from __future__ import annotations

from enum import StrEnum

LTI = "https://purl.imsglobal.org/spec/lti/claim/"
MESSAGE_TYPE = LTI + "message_type"
VERSION = LTI + "version"
DEPLOYMENT_ID = LTI + "deployment_id"
TARGET_LINK_URI = LTI + "target_link_uri"
RESOURCE_LINK = LTI + "resource_link"
ROLES = LTI + "roles"
CONTEXT = LTI + "context"
RESOURCE_LINK_REQUEST = "LtiResourceLinkRequest"
DEEP_LINKING_REQUEST = "LtiDeepLinkingRequest"
DEEP_LINKING_RESPONSE = "LtiDeepLinkingResponse"
LTI_DL = "https://purl.imsglobal.org/spec/lti-dl/claim/"
DEEP_LINKING_SETTINGS = LTI_DL + "deep_linking_settings"
CONTENT_ITEMS = LTI_DL + "content_items"
DEEP_LINKING_DATA = LTI_DL + "data"
LTI_VERSION = "1.3.0"

NRPS = "https://purl.imsglobal.org/spec/lti-nrps/claim/namesroleservice"
NRPS_SCOPE = "https://purl.imsglobal.org/spec/lti-nrps/scope/contextmembership.readonly"
NRPS_MEDIA_TYPE = "application/vnd.ims.lti-nrps.v2.membershipcontainer+json"

AGS = "https://purl.imsglobal.org/spec/lti-ags/claim/endpoint"
AGS_LINEITEM_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/lineitem"
AGS_SCORE_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/score"
LINEITEM_MEDIA_TYPE = "application/vnd.ims.lis.v2.lineitem+json"
LINEITEMS_MEDIA_TYPE = "application/vnd.ims.lis.v2.lineitemcontainer+json"
SCORE_MEDIA_TYPE = "application/vnd.ims.lis.v1.score+json"

MEMBERSHIP = "http://purl.imsglobal.org/vocab/lis/v2/membership#"
TEACHING_ASSISTANT = (
    "http://purl.imsglobal.org/vocab/lis/v2/membership/Instructor#TeachingAssistant"
)


class CourseRole(StrEnum):
    """What an LMS user is in the nxtlab course of the launch's context."""

    INSTRUCTOR = "instructor"
    ASSISTANT = "assistant"
    STUDENT = "student"


def course_role(roles: list[str]) -> CourseRole | None:
    """The course role of an LTI ``roles`` claim: TeachingAssistant → assistant, Instructor →
    instructor, Learner → student (the first that applies, in that order); None when the claim
    holds none of them (e.g. only institution roles). Context roles may be written in full or
    as their short names (``Instructor``), as the standard allows."""
    names = set(roles)
    if TEACHING_ASSISTANT in names or "Instructor#TeachingAssistant" in names:
        return CourseRole.ASSISTANT
    if {MEMBERSHIP + "Instructor", "Instructor"} & names:
        return CourseRole.INSTRUCTOR
    if {MEMBERSHIP + "Learner", "Learner"} & names:
        return CourseRole.STUDENT
    return None
