// <shot-timeline>: the stages of the current shot request (request, photo, vision, plan, sent,
// receipt) with their state, time and attempts, as bars on one time axis.

const LABELS = {
  request: "request", photo: "photo", vision: "vision", plan: "plan",
  sent: "sent", receipt: "receipt",
};

class ShotTimeline extends HTMLElement {
  connectedCallback() {
    this.render();
  }

  setTimeline(timeline) {
    this.timeline = timeline;
    this.render();
  }

  render() {
    const tl = this.timeline;
    this.innerHTML = "";
    if (!tl) {
      this.innerHTML = '<p class="muted">no shot request yet</p>';
      return;
    }
    const head = document.createElement("p");
    head.className = `timeline-head outcome-${tl.outcome}`;
    head.textContent = `${tl.run} · ${tl.source} · ${tl.outcome} · ${tl.elapsed.toFixed(2)} s`;
    this.appendChild(head);
    const span = Math.max(tl.elapsed, ...tl.stages.map((s) => s.end || 0), 1e-3);
    const list = document.createElement("ol");
    list.className = "timeline";
    for (const s of tl.stages) {
      const li = document.createElement("li");
      li.className = `stage stage-${s.state}`;
      li.dataset.stage = s.name;
      const start = s.start ?? 0;
      const width = s.duration !== null ? Math.max(0.5, (100 * s.duration) / span) : 0;
      const time = s.duration !== null ? `${(s.duration * 1000).toFixed(0)} ms` : s.state;
      const tries = s.attempts > 1 ? ` · ${s.attempts} attempts` : "";
      li.innerHTML = `<span class="stage-name">${LABELS[s.name] || s.name}</span>
        <span class="stage-bar"><span style="margin-left:${(100 * start) / span}%;
        width:${width}%"></span></span>
        <span class="stage-time">${time}${tries}</span>`;
      if (s.detail) li.title = s.detail;
      list.appendChild(li);
    }
    this.appendChild(list);
  }
}

customElements.define("shot-timeline", ShotTimeline);
