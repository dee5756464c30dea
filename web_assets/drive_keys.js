// Arrow keys drive the robot by pressing and releasing the page's own drive
// buttons, so the keyboard goes through exactly the same (per-client,
// token-protected) controls as the mouse: a page without the buttons cannot
// drive with the keyboard either.
//
// The app injects this file through an HTML element of the GUI whose
// onerror handler evaluates it; the expression below is a function that gets
// that element. Its data-drive-keys attribute maps KeyboardEvent.key values
// to the DOM ids (viser uuids) of the buttons. Running it again (a re-render,
// a reconnect) only refreshes the mapping.
(function (element) {
  "use strict";
  var keys = JSON.parse(element.getAttribute("data-drive-keys") || "{}");
  var state = window.__robotDriveKeys;
  if (state) {
    state.keys = keys;
    return state;
  }
  state = { keys: keys, held: null, presses: 0 };
  window.__robotDriveKeys = state;

  function isFormElement(target) {
    if (!target || !target.tagName) return false;
    var tag = target.tagName.toLowerCase();
    return tag === "input" || tag === "textarea" || tag === "select" || target.isContentEditable;
  }

  function button(key) {
    var id = state.keys[key];
    return id ? document.getElementById(id) : null;
  }

  function pointer(type, target) {
    target.dispatchEvent(
      new PointerEvent(type, {
        bubbles: true,
        cancelable: true,
        composed: true,
        button: 0,
        buttons: type === "pointerdown" ? 1 : 0,
        pointerId: 7001,
        pointerType: "mouse",
        isPrimary: true,
      })
    );
  }

  function release() {
    if (state.held === null) return;
    var held = state.held;
    state.held = null;
    if (held.target.isConnected) pointer("pointerup", held.target);
  }

  window.addEventListener(
    "keydown",
    function (event) {
      var target = button(event.key);
      if (target === null) return; // not a drive key, or this page cannot drive
      if (isFormElement(event.target) || isFormElement(document.activeElement)) return;
      // Keep viser's own camera keys (and page scrolling) out of it.
      event.preventDefault();
      event.stopImmediatePropagation();
      if (state.held !== null && state.held.key === event.key) return; // auto-repeat
      release();
      pointer("pointerdown", target);
      state.held = { key: event.key, target: target };
      state.presses += 1;
    },
    true
  );

  window.addEventListener(
    "keyup",
    function (event) {
      if (state.held === null || state.held.key !== event.key) return;
      event.preventDefault();
      event.stopImmediatePropagation();
      release();
    },
    true
  );

  window.addEventListener("blur", release);
  document.addEventListener("visibilitychange", function () {
    if (document.hidden) release();
  });
  return state;
})
