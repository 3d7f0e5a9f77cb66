// The site menu on a narrow screen: a "Menu" button that shows and hides the links (a
// disclosure: Enter or Space toggles it, Escape closes it and returns to the button). On a wide
// screen the links are always shown and the button is not. Without JavaScript the links stay
// shown and wrap.

const header = document.querySelector(".site-header");
const toggle = document.getElementById("menu-toggle");
const menu = document.getElementById("site-menu");

function setOpen(open) {
  toggle.setAttribute("aria-expanded", String(open));
  header.dataset.menu = open ? "open" : "closed";
}

if (header && toggle && menu) {
  toggle.hidden = false;
  setOpen(false);
  toggle.addEventListener("click", () => setOpen(toggle.getAttribute("aria-expanded") !== "true"));
  header.addEventListener("keydown", (event) => {
    if (event.key !== "Escape" || toggle.getAttribute("aria-expanded") !== "true") return;
    setOpen(false);
    toggle.focus();
  });
}
