// The page around the viewer: point the iframe at the viser client with a websocket on this same
// origin (relayed to viser by the server), list the PNG layers and artifacts, show a status line.
(function () {
  const wsScheme = location.protocol === "https:" ? "wss://" : "ws://";
  const socket = wsScheme + location.host + "/viewer/ws";
  document.getElementById("viewer").src = "/viewer/?websocket=" + encodeURIComponent(socket);

  function fillLinks(id, url, href) {
    fetch(url).then((r) => r.json()).then((names) => {
      const menu = document.getElementById(id);
      for (const name of names) {
        const a = document.createElement("a");
        a.href = href(name);
        a.textContent = name;
        a.target = "_blank";
        menu.appendChild(a);
      }
    });
  }
  fillLinks("layer-links", "/api/layers", (n) => "/api/layers/" + n + ".png");
  fillLinks("artifact-links", "/api/artifacts", (n) => "/api/artifacts/" + n);

  const status = document.getElementById("status");
  function poll() {
    fetch("/api/state").then((r) => r.json()).then((s) => {
      const mode = s.running ? "running" : s.done ? s.status : "paused";
      status.textContent =
        `${s.world} · ${s.strategy} · step ${s.step} · t ${s.metrics.t_s.toFixed(0)} s · ` +
        `coverage ${(100 * s.metrics.informative_coverage).toFixed(0)} % · ${mode}`;
    }).catch(() => { status.textContent = "server unreachable"; })
      .finally(() => setTimeout(poll, 1500));
  }
  poll();
})();
