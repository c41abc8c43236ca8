"""``POST /api/camera/frame``: a photo from a camera (the phone page or any client)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool

from app.server.deps import Authorized, ServicesDep, read_image_upload
from app.server.schemas import FrameAccepted, request_body, responses

router = APIRouter(prefix="/api/camera", tags=["camera"])


@router.post(
    "/frame", status_code=202, dependencies=[Authorized], response_model=None,
    summary="a photo from a camera",
    openapi_extra=request_body("the photo: raw JPEG/PNG body, or multipart field 'file'"),
    responses={**responses(None, "", 400, 401, 413, 415), 202: {
        "model": FrameAccepted, "description": "accepted; used_for says what it became"}},
)
async def camera_frame(request: Request, services: ServicesDep) -> dict:
    """Body: a JPEG/PNG image, raw or as multipart field ``file``.

    ``used_for`` says what the photo became: ``capture`` (it answered the capture request of a
    shot request in hand), ``plan`` (no request was waiting: it is detected and planned for the
    dashboard), ``stored`` (a request is in hand and did not ask for it: kept on disk only).
    """
    data = await read_image_upload(request, services.settings.upload_limit)
    await run_in_threadpool(services.vision.decode, data)  # not an image → 415 now, not later
    used_for = services.pipeline.frame(data)
    return {"accepted": True, "used_for": used_for, "bytes": len(data)}
