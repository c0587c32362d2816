// remote.js — server-side rendering: send the view over a WebSocket, show the JPEGs that come
// back. At most DEPTH requests are in flight (2: the server renders the next view while this
// page receives and decodes the last), a view changed meanwhile is sent when a frame
// arrives, and the server renders only the newest request it holds, so the stream runs as
// fast as the server renders and never queues stale views.
const DEPTH = 2;

export class RemoteRenderer {
  constructor(canvas, url) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.url = url;
    this.pending = null;     // newest view not yet sent
    this.inFlight = 0;
    this.frames = 0;
    this.last = null;        // header of the last frame shown
    this.onframe = null;
    this.onerror = null;
    this.onclose = null;
    this.id = 0;
    // Replies are decoded one after another: createImageBitmap may finish out of order,
    // and a reply to an older request drawn after a newer one would leave a stale frame.
    this.queue = Promise.resolve();
    this.connect();
  }

  connect() {
    this.ready = new Promise((resolve, reject) => {
      const ws = new WebSocket(this.url);
      ws.binaryType = 'arraybuffer';
      ws.onopen = () => { this.ws = ws; resolve(); this.flush(); };
      ws.onerror = () => reject(new Error('the server-side renderer is unreachable'));
      ws.onclose = () => { this.ws = null; this.inFlight = 0; if (this.onclose) this.onclose(); };
      ws.onmessage = (ev) => {
        this.queue = this.queue.then(() => this.receive(ev.data))
          .catch((e) => { if (this.onerror) this.onerror(e.message || String(e)); });
      };
    });
    return this.ready;
  }

  request(view) {
    this.pending = view;
    this.flush();
  }

  flush() {
    if (!this.ws || this.inFlight >= DEPTH || !this.pending) return;
    const v = { ...this.pending, id: ++this.id };
    this.pending = null;
    this.inFlight++;
    this.ws.send(JSON.stringify(v));
  }

  async receive(buf) {
    const n = new DataView(buf).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
    try {
      if (header.error) {
        if (this.onerror) this.onerror(header.error);
      } else if (!this.last || header.id > this.last.id) {
        const blob = new Blob([new Uint8Array(buf, 4 + n)], { type: `image/${header.format}` });
        const bmp = await createImageBitmap(blob);
        if (this.canvas.width !== bmp.width || this.canvas.height !== bmp.height) {
          this.canvas.width = bmp.width; this.canvas.height = bmp.height;
        }
        this.ctx.drawImage(bmp, 0, 0);
        bmp.close();
        this.frames++;
        this.last = header;
        if (this.onframe) this.onframe(header);
      }
    } finally {
      // A request the server skipped (a newer one replaced it) gets no reply: the reply to
      // the newest one settles every older request.
      this.inFlight = header.id === this.id ? 0 : Math.max(0, this.inFlight - 1);
      this.flush();
    }
  }

  close() { if (this.ws) this.ws.close(); }
}
