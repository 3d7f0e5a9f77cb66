"""nxtlab as an LTI 1.3 tool: platforms (LMSs) registered by lab staff, the tool's keys, the
OIDC login and the resource-link launch."""
