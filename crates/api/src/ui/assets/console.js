// skillgraph console: enhancements only. Every page works without this file; with it, times
// show in the browser's locale, live sections refresh, copy buttons copy, the family select
// switches the query form, and the upload form shows only the chosen class's fields.
"use strict";

(function () {
  document.documentElement.classList.add("js");
  const POLL_MS = 2000;

  function localTimes(root) {
    for (const el of root.querySelectorAll("time[datetime]")) {
      const d = new Date(el.getAttribute("datetime"));
      if (!Number.isNaN(d.getTime())) {
        el.title = el.getAttribute("datetime");
        el.textContent = d.toLocaleString();
      }
    }
  }

  // A section with data-live="URL" is replaced by the HTML that URL returns, every POLL_MS,
  // until the new section no longer names a URL (the run or job has finished).
  function poll(el) {
    const url = el.getAttribute("data-live");
    if (!url) return;
    setTimeout(async function () {
      try {
        const response = await fetch(url, { credentials: "same-origin", headers: { accept: "text/html" } });
        if (!response.ok) return;
        const template = document.createElement("template");
        template.innerHTML = (await response.text()).trim();
        const fresh = template.content.firstElementChild;
        if (!fresh) return;
        el.replaceWith(fresh);
        localTimes(fresh);
        poll(fresh);
      } catch (_) {
        poll(el);
      }
    }, POLL_MS);
  }

  function copyButtons() {
    for (const button of document.querySelectorAll("button[data-copy]")) {
      const source = document.getElementById(button.getAttribute("data-copy"));
      if (!source || !navigator.clipboard) continue;
      button.hidden = false;
      button.addEventListener("click", async function () {
        try {
          await navigator.clipboard.writeText(source.textContent.trim());
          button.textContent = "Copied";
        } catch (_) {
          button.textContent = "Select and copy";
        }
        setTimeout(function () { button.textContent = "Copy"; }, 2000);
      });
    }
  }

  function autosubmit() {
    for (const select of document.querySelectorAll("select[data-autosubmit]")) {
      select.addEventListener("change", function () { select.form.submit(); });
    }
  }

  // Upload: the new-class fields show only when "a new class" is chosen, and for a new task
  // class only the chosen family's features.
  function reveal() {
    for (const select of document.querySelectorAll("select[data-reveal]")) {
      const target = document.getElementById(select.getAttribute("data-reveal"));
      if (!target) continue;
      const update = function () {
        const value = select.value;
        const exact = target.getAttribute("data-when");
        const prefix = target.getAttribute("data-when-prefix");
        const show = exact !== null ? value === exact : value.startsWith(prefix);
        target.hidden = !show;
        const family = show && prefix !== null ? value.slice(prefix.length + 1) : null;
        for (const fs of target.querySelectorAll("fieldset[data-family]")) {
          fs.hidden = fs.getAttribute("data-family") !== family;
        }
      };
      select.addEventListener("change", update);
      update();
    }
  }

  document.addEventListener("DOMContentLoaded", function () {
    localTimes(document);
    for (const el of document.querySelectorAll("[data-live]")) poll(el);
    copyButtons();
    autosubmit();
    reveal();
  });
})();
