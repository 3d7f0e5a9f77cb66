"""LEGO Communication Protocol (LCP) codec and the real-brick device."""
